/*
 * view_assets.h - the live view's files, embedded in the binary at build
 * time (CMake writes view_assets.c from cli/assets/ and uPlot's dist/, see
 * cmake/embed.cmake), so the page needs no network and no file at run
 * time. Without uPlot at build time its two arrays are empty (length 0):
 * the page then says the chart is unavailable and shows the rest.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_CLI_VIEW_ASSETS_H
#define FES_CLI_VIEW_ASSETS_H

#include <stddef.h>

extern const unsigned char view_asset_index_html[];
extern const size_t view_asset_index_html_len;
extern const unsigned char view_asset_view_js[];
extern const size_t view_asset_view_js_len;
extern const unsigned char view_asset_view_css[];
extern const size_t view_asset_view_css_len;
extern const unsigned char view_asset_uplot_js[];
extern const size_t view_asset_uplot_js_len;
extern const unsigned char view_asset_uplot_css[];
extern const size_t view_asset_uplot_css_len;

#endif
