"""dyngrasp.robots"""
