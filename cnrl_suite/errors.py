"""Errors a malformed concept network raises; each names the nodes involved."""


class ConceptNetworkError(ValueError):
    """A concept network that cannot run as built."""


class CycleError(ConceptNetworkError):
    pass


class MissingChildError(ConceptNetworkError):
    pass


class DuplicateNameError(ConceptNetworkError):
    pass


class SpecMismatchError(ConceptNetworkError):
    pass


class UnknownConceptError(ConceptNetworkError, KeyError):
    pass
