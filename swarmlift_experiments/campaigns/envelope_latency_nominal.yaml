# Where the law holds on the paper's nominal mission: the sweep of envelope_latency.yaml
extends: envelope_latency
name: envelope_latency_nominal
description: the paper's nominal mission; the state link's latency (s)
base: nominal
