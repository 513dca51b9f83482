# Where the law holds on the paper's nominal mission: the sweep of envelope_command_latency.yaml
extends: envelope_command_latency
name: envelope_command_latency_nominal
description: the paper's nominal mission; the command link's latency (s)
base: nominal
