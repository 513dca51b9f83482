# Where the law holds on case 2 (the gust): the sweep of envelope_latency.yaml
extends: envelope_latency
name: envelope_latency_case2
description: case 2 (the gust); the state link's latency (s)
base: case2_wind
