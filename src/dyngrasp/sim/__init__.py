"""dyngrasp.sim"""
