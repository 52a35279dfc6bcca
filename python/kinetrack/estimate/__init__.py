"""kinetrack.estimate"""
