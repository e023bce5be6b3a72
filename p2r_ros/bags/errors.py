"""The bag layer's failure that callers tell apart from others: a bag that cannot be read or written."""


class BagError(ValueError):
    """A bag that cannot be read or written, with a reason the user can act on."""
