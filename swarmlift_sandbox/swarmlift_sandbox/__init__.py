"""Run processes where they reach no network but their own, and end them in bounded time."""
