"""cgpann: CGPANN neuroevolution on the double-pole cart, on two cross-validated physics backends."""

__version__ = "0.1.0"
