"""kinetrack.bench"""
