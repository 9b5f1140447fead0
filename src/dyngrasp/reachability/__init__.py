"""dyngrasp.reachability"""
