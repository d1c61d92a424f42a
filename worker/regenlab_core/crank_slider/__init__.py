"""Crank-slider ballscrew knee actuator with a supercapacitor (the crank-slider paper).

Kinematics (W1)–(W3), the basic (W4)–(W6), Coulomb-friction (W7)–(W9) and efficiency-friction
(W10)–(W12) models, u-inversion (W13)–(W17), the online simulation under that u with the
energy of every element, (W19) tracking and (W20) axial force, and BBO over Table II (W18).
"""
