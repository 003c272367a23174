"""The gripper tools: one module per tool, each with its close (take hold), hold (check it still holds) and
release."""
