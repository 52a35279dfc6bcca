"""kinetrack.present"""
