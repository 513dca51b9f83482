# Where the law holds on case 2 (the gust): the sweep of envelope_command_latency.yaml
extends: envelope_command_latency
name: envelope_command_latency_case2
description: case 2 (the gust); the command link's latency (s)
base: case2_wind
