"""Elastodynamic theory of slow detachment waves at an elastic-rigid interface.

The package solves the coupled singular integral equations of Ansari &
Viswanathan ("Opposite moving detachment waves mediate stick-slip friction at
soft interfaces") for every Poisson ratio and provides the derived fields,
the existence diagram of the two branches, stress intensity factors, process
zone and phase diagram. It never imports :mod:`pipeline`.
"""
