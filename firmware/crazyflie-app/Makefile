# Out-of-tree Crazyflie app: `make` builds the firmware with this app,
# `make cload` flashes it over the radio. Point CRAZYFLIE_BASE at a
# crazyflie-firmware checkout; DVG_BLOB at the blob to fly.
CRAZYFLIE_BASE ?= ../../../crazyflie-firmware
export DVG_BLOB ?= $(CURDIR)/../qemu/blobs/two_goals.dvgb

include $(CRAZYFLIE_BASE)/tools/make/oot.mk
