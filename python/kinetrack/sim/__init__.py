"""kinetrack.sim"""
