"""Passive PWM motor braking (dissertation chapters 3–4): a motor made to act as a strictly
passive, regenerating brake by PWM shorting of its leads."""
