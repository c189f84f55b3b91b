"""Files in and out: bags (``flexlink record``, ``flexlink report``), recordings for
identification, figures and animations.
"""
