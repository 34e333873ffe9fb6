"""Errors a user can cause; the CLI prints them as one line each, without a traceback."""


class UserError(Exception):
    """A mistake in a workflow, a path or a run directory, with the file or field named."""


class WorkflowError(UserError):
    """A workflow file that cannot be used; ``problems`` holds one line per problem."""

    def __init__(self, path, problems: list[str]):
        self.path = str(path)
        self.problems = list(problems)
        super().__init__("\n".join(f"{self.path}: {p}" for p in self.problems))


class ClipError(Exception):
    """One clip cannot be processed; the others go on."""
