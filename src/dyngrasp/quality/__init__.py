"""dyngrasp.quality"""
