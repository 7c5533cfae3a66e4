#!/usr/bin/env python3
"""A real client no one here wrote: Bitcraze's cflib, through its own UDP
driver, talks to one simulated drone (`host-link drone`). The host side of
the protocol is written here again, from docs/protocol.md, with the
`cryptography` package's AES-CMAC: frames signed here must fly, the
drone's reports must verify here, and frames signed with another key or
replayed must get no answer.

Usage: cflib_client.py URI KEY_FILE STATE_DIM
Prints `answered N forged_answered M replay_answered K`."""
import math
import struct
import sys

from cflib.crtp.crtpstack import CRTPPacket
from cflib.crtp.udpdriver import UdpDriver
from cryptography.hazmat.primitives.ciphers import algorithms
from cryptography.hazmat.primitives.cmac import CMAC

uri, key_file, dim = sys.argv[1], sys.argv[2], int(sys.argv[3])
key_id, key_hex = open(key_file).read().strip().split(":")
key_id, key = int(key_id), bytes.fromhex(key_hex)


def tag(k, counter, *parts):
    c = CMAC(algorithms.AES(k))
    c.update(struct.pack("<I", counter))
    for p in parts:
        c.update(p)
    return c.finalize()[:4]


def fixed(v):
    return max(-32768, min(32767, int(math.floor(abs(v) * 1000 + 0.5)) * (1 if v >= 0 else -1)))


def fragments(k, counter, state):
    chunks = [state[i:i + 10] for i in range(0, len(state), 10)]
    out = []
    for i, ch in enumerate(chunks):
        c = counter + i
        first = bytes([0x10 | key_id])
        signed = bytes([(i << 4) | len(chunks), 0xFF]) + b"".join(struct.pack("<h", fixed(v)) for v in ch)
        out.append(first + struct.pack("<H", c & 0xFFFF) + signed + tag(k, c, first, signed))
    return out


driver = UdpDriver()
driver.connect(uri, None, None)


def send(payload):
    pk = CRTPPacket()
    pk.port = 13
    pk.channel = 2
    pk.data = payload
    driver.send_packet(pk)


def answer(wait):
    pk = driver.receive_packet(wait)
    while pk is not None and not (pk.port == 13 and pk.channel == 2):
        pk = driver.receive_packet(wait)
    return pk


counter = 1
answered = 0
for frame in range(20):
    state = [0.01 * frame + 0.001 * i for i in range(dim)]
    packets = fragments(key, counter, state)
    counter += len(packets)
    for p in packets:
        send(p)
    pk = answer(1.0)
    if pk is None:
        continue
    data = bytes(pk.data)
    last = counter - 1
    # The report's counter: the latest value <= the last sent with its low bits.
    low = struct.unpack("<H", data[1:3])[0]
    full = last - ((last - low) & 0xFFFF)
    ok = (
        len(data) == 27
        and data[0] == 0x30 | key_id
        and data[3] == 0
        and tag(key, full, data[0:1], data[3:23]) == data[23:27]
        and struct.unpack("<H", data[21:23])[0] == (last - len(packets) + 1) & 0xFFFF
    )
    answered += ok

forged = 0
for p in fragments(bytes(16), counter, [0.5] * dim):
    send(p)
forged += answer(0.5) is not None
replayed = 0
for p in fragments(key, counter - len(fragments(key, 0, [0.0] * dim)), [0.0] * dim):
    send(p)
replayed += answer(0.5) is not None
print(f"answered {answered} forged_answered {forged} replay_answered {replayed}")
driver.close()
