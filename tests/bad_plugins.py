"""Broken proposer plugins for the bad-input corpus (`--proposer bad_plugins:NAME`)."""

NOT_CALLABLE = 42


def no_propose(**options):
    return object()


class WrongCandidates:
    """Returns dicts, not GraspCandidates."""

    name = "wrong-candidates"

    def propose(self, observation):
        return [{"u": 1.0, "v": 2.0}]


class FingersOnly(WrongCandidates):
    tools = ("fingers",)
