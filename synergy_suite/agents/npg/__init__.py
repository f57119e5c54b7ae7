"""Natural Policy Gradient, Acme-style: config, networks, learning, acting, builder.

Importing this package imports no JAX; `learning` and `networks` do, `acting` does not.
"""
