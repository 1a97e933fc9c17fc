"""Learned models beside the agents: :mod:`lyajax.models.crm`, the Conditional Representation
Model of thesis §4-4 (a CVAE with prior N(c, I) and the W2 constraint distance)."""
