"""``robot-runtime run`` and ``robot-runtime nest`` (placeholder until the control loop lands)."""


def register(sub) -> None:
    pass
