"""dyngrasp.motions"""
