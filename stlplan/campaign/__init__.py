"""Campaigns (issue 19): many missions, parameters, seeds and disturbed loops on Dask.

Many missions, parameters, seeds and disturbed closed loops run on a Dask engine
(``engine``), their results kept row by row in the campaign's folder (``store``);
``stlplan sweep`` (``campaign_file``, ``sweep``, ``report``, ``command``) and
``stlplan falsify`` (``falsify``) are built on them. Import the submodules: this
package imports nothing heavy on its own.
"""
