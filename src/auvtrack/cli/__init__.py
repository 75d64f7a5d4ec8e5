"""auvtrack.cli."""


def dispatch(args, key: str, commands: dict) -> int:
    """Run the command of a module that registers several: ``commands[getattr(args, key)](args)``."""
    from auvtrack.errors import ConfigurationError

    command = getattr(args, key, None)
    if command not in commands:
        raise ConfigurationError(f"command {command!r} is unknown; allowed: {', '.join(map(repr, commands))}",
                                 field="command")
    return commands[command](args)
