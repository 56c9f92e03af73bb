# An impulse on the pelvis along its lateral axis at each heel strike, uniform in [-m, m] (magnitude
# m in N s), drawn once per bout from the seed and scaled by the magnitude (walker3d; spec section 6).
name: lateral_impulse
