"""swarmlift_bringup: the launcher and the tools (recorder, replay, bags, plots, the in-process
runner, agent control, the chaos test).
"""
