"""Pure loss functions, each citing its thesis equation."""
