"""dyngrasp.pipeline"""
