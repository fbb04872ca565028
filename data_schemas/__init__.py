"""The JSON Schemas of every file groundrun reads or writes, installed as ``pipeline.data_schemas``.

This folder is data, not code: ``pipeline.schemas`` loads the ``*.schema.json`` files from it.
"""
