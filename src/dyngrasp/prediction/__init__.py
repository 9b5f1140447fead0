"""dyngrasp.prediction"""
