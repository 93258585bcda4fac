"""The simulate command (filled in with the closed loop)."""


def add_commands(sub) -> None:
    pass
