"""hardware: real IWR6843ISK recordings -> Capture (docs/ARCHITECTURE.md). numpy/scipy/h5py/pyserial only.

    ticfg        TI mmWave CLI .cfg and mmWave Studio *.mmwave.json -> RadarConfig (+ ADC layout)
    dca1000      DCA1000 adc_data.bin -> complex64 [frame, loop, tx, rx, sample] (memory-mapped)
    dca1000_udp  live DCA1000 capture from its UDP data port, with a loss report
    tlv          out-of-box demo UART TLV stream -> frames of points (robust to byte loss)
    iwr6843      Board: the demo's CLI and data serial ports; record()
    (the stand-in board on pseudo-terminals for tests: millipcd.testing.fake_board)
    poses        phone poses (TUM, ARCore CSV) -> world_T_radar at radar frame times
    clocksync    phone-to-radar clock offset from motion
    importer     all of it -> a *.capture.h5 (``millipcd hw import``)
"""
