"""dyngrasp.planning"""
