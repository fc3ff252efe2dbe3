"""refcla's property suite, runnable against any implementation through an adapter.

Run it against your port from your own CI::

    pytest -p refcla.golden.conformance.plugin --pyargs refcla.golden.conformance \
        --adapter MODULE:OBJECT
    pytest -p refcla.golden.conformance.plugin --pyargs refcla.golden.conformance \
        --adapter-exec 'CMD'
    refcla conformance --adapter MODULE:OBJECT

(``REFCLA_ADAPTER=MODULE:OBJECT pytest --pyargs refcla.golden.conformance`` works without
``-p``.) Without an adapter the suite checks refcla itself. The adapter protocol is the
one of ``refcla golden check`` (``refcla.golden.adapter``); a method the adapter does not
implement skips the properties that need it.

The properties are invariants, not comparisons with refcla's numbers: the frozen region
is never swapped, swaps conserve the buffer's contents, lifetimes follow the writes and
swaps, the segmentation partitions the buffer as Eq. (9) and Alg. 2 say, and stratified
sampling draws each stratum's leaf and reproduces P(j).
"""
