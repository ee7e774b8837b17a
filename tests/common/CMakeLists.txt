cloudgi_test(common_test LABELS unit SOURCES blob_formats_test.cc LIBS cloudgi_common)
