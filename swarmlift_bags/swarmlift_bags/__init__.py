"""Record, replay, recover and summarize the MCAP bags of swarmlift missions."""
