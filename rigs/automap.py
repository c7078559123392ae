def auto_map(*a, **k):
    raise NotImplementedError
