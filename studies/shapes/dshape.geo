// A D-shaped pillar (a half disc, flat side facing -x), diameter 1 a.
// Only the boundary curves: postarray meshes them and walks them into one closed outline.
r = 0.5;
Point(1) = {0, 0, 0};
Point(2) = {0, r, 0};
Point(3) = {r, 0, 0};
Point(4) = {0, -r, 0};
Circle(1) = {2, 1, 3};
Circle(2) = {3, 1, 4};
Line(3) = {4, 2};
