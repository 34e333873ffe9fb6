"""Pure array functions, one step of the labelling method each.

Glossary (Zhou et al., "Dynamic Objects Segmentation for Visual Localization in
Urban Environments", Section III-B):

OFS
    Original frame set: the frames kept from one static-camera clip.
TFS
    Training frame set: the query frames sampled from an OFS; each one gets a mask.
ADF
    Absolute difference frame: ``|query - other|`` for one other OFS frame.
BDF
    Binary difference frame: an ADF thresholded at its own mean + k x std.
vote count
    Per pixel, how many BDFs of a query are 1; a pixel is dynamic when the count
    exceeds ``tau_c`` times the number of BDFs.

Modules, in the order of the method: :mod:`stages.sampling` (OFS, TFS),
:mod:`stages.difference` (ADF), :mod:`stages.threshold` (BDF),
:mod:`stages.voting`, :mod:`stages.superpixels`, :mod:`stages.morphology`,
:mod:`stages.instances`. Nothing here reads or writes files, or knows about
Dask, zarr or workflows: that is :mod:`pipeline`.
"""
