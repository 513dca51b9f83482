"""Run many missions: campaigns of sampled cases and the chaos test."""
