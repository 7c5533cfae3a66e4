# Out-of-tree Crazyflie app: `make` builds the firmware with this app into
# build/cf2.bin, `make cload` flashes it over the radio. CRAZYFLIE_BASE is
# a crazyflie-firmware checkout (scripts/firmware.sh unpacks the vendored
# snapshot); DVG_BLOB the blob to fly. Works from any directory
# (`make -C firmware/crazyflie-app`).
CRAZYFLIE_BASE ?= ../../../crazyflie-firmware
export DVG_BLOB ?= $(CURDIR)/../qemu/blobs/two_goals.dvgb

# oot.mk defaults OOT to $(PWD), which is the caller's directory under
# `make -C`, and OOT_CONFIG to $(OOT)/oot-config; ours is app-config.
OOT := $(CURDIR)
OOT_CONFIG := $(OOT)/app-config

include $(CRAZYFLIE_BASE)/tools/make/oot.mk
