# The nominal mission with three agents, for the mission tests whose check does not depend on
# the swarm's size: three agents start on half the CPU of seven and fly twice as fast.
extends: ../../swarmlift/scenarios/nominal.yaml
name: trio
physics: {n: 3}
