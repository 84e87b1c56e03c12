// Per-band min / max / mean of the 8-bit samples of L7_ETMs.tif (349 x 352, 6 samples, deflate,
// directory at offset 8). Recorded from an independent read: a stand-alone IFD parser + zlib inflate
// written for the cross-check (not project code), which agreed with `msvs info` to every digit.
constexpr std::array<Stat, 6> kExpected = {{{47, 255, 79.147719133},
                                            {32, 255, 67.574645090},
                                            {21, 255, 64.358858101},
                                            {9, 255, 59.235412868},
                                            {1, 255, 83.182664756},
                                            {1, 255, 59.975205132}}};
