"""The galaxy model in JAX (luminosity function, colours, K-corrections, sizes, bias), the
built-in BGS-like mock drawn from it, and catalogue reading and cuts."""
