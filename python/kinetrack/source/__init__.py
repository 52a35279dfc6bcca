"""kinetrack.source"""
