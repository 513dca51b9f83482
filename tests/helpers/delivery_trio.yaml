# The shipped delivery with three agents, for the run-time goal tests: three agents start on
# half the CPU of seven and fly twice as fast.
extends: ../../swarmlift/scenarios/delivery.yaml
name: delivery_trio
physics: {n: 3}
