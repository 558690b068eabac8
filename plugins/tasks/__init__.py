"""Applications: one package per task, each registered through the ``manipipe`` entry points like a third party's."""
