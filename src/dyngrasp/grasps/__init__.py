"""dyngrasp.grasps"""
