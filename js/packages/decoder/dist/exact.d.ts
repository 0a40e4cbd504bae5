export declare const TWO_32 = 4294967296;
/** Floor division `a // b` for integers `|a| < 2^53`, `b > 0`: `Math.floor(a / b)` (spec
 * 1.1).  Exact: if `a / b` is not an integer, it is at least `1 / b` from the next
 * integer, and the division rounds it by at most `|a / b| 2^-53 < 1 / b`. */
export declare function floorDiv(a: number, b: number): number;
/** `bitlength(x)` of spec sections 5.1 and 8: the number of binary digits of `x >= 0`. */
export declare function bitLength(x: number): number;
/** `sign(x)`: 1, 0 or -1.  Without branches (V8 turns each comparison into a 0 or 1):
 * the signs of residuals and their sums are unpredictable, and a mispredicted branch
 * costs more than the two comparisons. */
export declare function sign(x: number): number;
