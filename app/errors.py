"""The errors a user's input can cause, in a module that imports nothing, so the command line
can catch them without loading what raises them."""


class ConfigError(Exception):
    """The experiment file has problems; `problems` holds one line per problem."""

    def __init__(self, problems: list[str]) -> None:
        super().__init__("\n".join(problems))
        self.problems = problems
