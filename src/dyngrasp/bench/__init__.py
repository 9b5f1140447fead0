"""dyngrasp.bench"""
