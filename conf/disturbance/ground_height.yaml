# Random flat patches, one under each landing foot, heights uniform in [-m/2, m/2]
# (magnitude m = upper minus lower bound, in m). The pattern is drawn once per bout from
# the seed and scaled by the magnitude.
name: ground_height
