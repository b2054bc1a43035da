"""Models, the data pipeline, training, DART estimation, evaluation and the policy runtime.

May import `sim` and `storage`; nothing of ours imports it but `app`.
"""
