"""The HTTP API beyond driving, one router per concern (episodes, jobs, policy, DART)."""
