"""placeholder"""
def nlp_seed(prob, extra, deadline, multistart=4):
    return None
